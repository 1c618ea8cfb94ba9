"""flowfield package."""
