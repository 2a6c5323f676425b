"""The solve methods, one module each."""
