# Conda environment for mobman.  Conda supplies only the interpreter (and pip);
# every Python package comes from PyPI with the exact pins of requirements.lock,
# so conda and `make venv` users get the same environment.  The `-e ..` line
# installs mobman itself in editable mode (conda runs pip from this file's
# directory, so both paths are relative to environment/).
#   conda env create -f environment/environment.yml && conda activate mobman
name: mobman
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -r requirements.lock
      - -e ..
