"""The data agvcoord works on: roadmaps, snapshots, tasks and results; pure, no files."""
