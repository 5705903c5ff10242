"""daemon: the service that owns a crane (100 Hz loop, safety, runs, REST/WebSocket API)."""
