# Command-line tools beside accumctl.
