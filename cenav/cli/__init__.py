"""Command-line interface of CE-Nav (`cenav-cli`)."""
