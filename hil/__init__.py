"""The lab bench: CLI, config loader, runtimes, telemetry, experiments."""
