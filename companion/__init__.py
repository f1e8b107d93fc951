"""Offboard companion running the Kumar-Roy-Sujit geometric tracking controller."""

__version__ = "0.1.0"
