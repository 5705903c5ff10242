"""The operator console: a Viser page showing the crane live, driving it through the daemon."""
