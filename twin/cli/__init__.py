"""Command-line front ends: each module parses arguments and calls library functions."""
