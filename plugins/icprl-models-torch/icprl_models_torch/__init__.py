"""A small torch world model for ICPRL: reads the annotated observation and the canonical action text of any env."""
