"""A small real environment (projectile physics, analytic) for exercising the ICPRL core from a test plugin."""
