"""The `ray` executor for ICPRL (`icprl bench --executor ray`)."""
