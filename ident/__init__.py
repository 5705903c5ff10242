"""ident."""
