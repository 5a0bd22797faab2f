"""The paper's reproduction: Experiments 1 and 2 (Tables I-III) on its grids and on Philadelphia."""
