"""Real-time hybrid tests (thesis ch. 2 and 4), designed and rehearsed offline."""
