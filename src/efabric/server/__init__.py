"""The E-Fabric service (paper section 3.1): scene bundles in over HTTP, jobs in worker processes,
results and live frames out (docs/server.md)."""
