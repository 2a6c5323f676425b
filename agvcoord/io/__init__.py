"""Files at the edge: reading, writing and the file formats."""
