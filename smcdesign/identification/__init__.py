"""Identification of LuGre friction and drive parameters from measured data."""
