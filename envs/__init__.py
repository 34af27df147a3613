"""Gymnasium environments OpenADTouch-v0 and OpenADGrasp-v0."""
