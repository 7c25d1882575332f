"""Contacts besides the feet: a hand brought onto a scene face, and the static
support region of contacts with any normals."""
