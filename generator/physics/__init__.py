"""Dynamic model: shaft elements, bearing contact, faults, assembly and solver (SI units)."""
