"""One module per ``servo-cli`` command."""
