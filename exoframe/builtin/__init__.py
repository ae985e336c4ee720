"""Zero-dependency reference plugins, registered through exoframe's own entry points."""
