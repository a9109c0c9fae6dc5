"""The core's own features, each a plugin on the public hooks (registered through the root pyproject's entry points)."""
