"""Reference signals and timed settings as an FMU, so a system travels with its inputs."""
