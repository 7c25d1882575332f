"""The whole wrench over contact points with any normals (P5 generalised)."""
