"""The paper, section by section: foot (4), com_path (5), blend and solve (6),
database (7), transition (3: the pipeline for one step)."""
