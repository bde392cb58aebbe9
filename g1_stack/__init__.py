"""g1-stack runtime: robot interface and backends, simulation, scenarios, metrics, CLI."""
