"""An OpenAI-compatible chat backend for ICPRL (policy and world model) and a loopback server for local VLMs."""
