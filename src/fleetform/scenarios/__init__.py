"""Shipped scenarios (the thesis studies) by name."""
