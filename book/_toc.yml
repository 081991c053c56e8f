# Table of contents; paths are relative to the repository root (the book's source root).
format: jb-book
root: book/intro
parts:
  - caption: The paper, section by section
    numbered: true
    chapters:
      - file: notebooks/01_endogenous_configuration
      - file: notebooks/02_variational_system
      - file: notebooks/03_gramian_dexterity
      - file: notebooks/04_jacobian_pseudoinverse
      - file: notebooks/05_extended_jacobian
      - file: notebooks/06_adjoint_jacobian
      - file: notebooks/07_simulations
  - caption: Beyond the paper
    numbered: true
    chapters:
      - file: notebooks/08_convergence_atlas
      - file: notebooks/09_robust_variants_and_peers
      - file: notebooks/10_truncation_motion_second_robot
      - file: notebooks/11_peers_casadi_ompl
      - file: notebooks/12_your_robot
      - file: notebooks/13_obstacles_null_space
  - caption: Reproduction
    chapters:
      - file: book/reproduction
      - file: book/scan
      - file: book/gallery
  - caption: Reference
    chapters:
      - file: book/equations
      - file: book/api
      - file: book/data
  - caption: About
    chapters:
      - file: book/build
      - file: book/rerun
      - file: book/cite
      - file: book/references
