# Table of contents: parts mirror the paper's sections (see book/intro.md).
format: jb-book
root: book/intro
parts:
  - caption: The structure and its analysis
    numbered: true
    chapters:
      - file: notebooks/01-control-structure
      - file: notebooks/02-terminal-value
  - caption: Reproducing the results
    numbered: true
    chapters:
      - file: notebooks/03-moga
      - file: notebooks/04-pareto-fronts
      - file: notebooks/05-does-chi-win
        sections:
          # A section of chapter 5, so that the chapters after it keep their numbers.
          - file: notebooks/05b-testing-the-verdict
  - caption: Beyond the paper
    numbered: true
    chapters:
      - file: notebooks/06-approximation
      - file: notebooks/07-stability
      - file: notebooks/08-robustness
      - file: notebooks/09-baselines
      - file: notebooks/10-your-plant
      - file: notebooks/11-across-the-class
      - file: book/verdict
  - caption: Appendices
    chapters:
      - file: notebooks/A1-explore
      - file: notebooks/A3-front-explorer
      - file: notebooks/A2-reproducibility
  - caption: Back matter
    chapters:
      - file: book/references
