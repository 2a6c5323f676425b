"""Offline: which segments collide, the sectors, and the precomputed cache contents."""
