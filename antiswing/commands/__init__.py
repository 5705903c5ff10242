"""antiswing/commands."""
