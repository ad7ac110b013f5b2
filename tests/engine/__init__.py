"""Tests of the native engine (a package, so that file names may repeat those of other test folders)."""
