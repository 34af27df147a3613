"""Packaged assets: MJCF models, the shipped detector checkpoint and policies with their cards."""
