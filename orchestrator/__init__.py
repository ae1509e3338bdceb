"""Co-simulation master, metrics, rerun logging, design tools and CLI."""
