"""mof_env package."""
