"""The operators, one module per panel section."""
