"""An example of a package that brings its own controller to TriCoD bench (README: Bring your own controller)."""
