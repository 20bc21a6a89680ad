"""Seed 001's spatial bending pneumatic soft actuator (SBPSA)."""
