"""Shared pytest setup for flexgust_ros (kept deliberately small)."""
import os

# Figures in tests must never need a display.
os.environ.setdefault('MPLBACKEND', 'Agg')
