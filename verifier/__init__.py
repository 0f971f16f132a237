"""verifier: formal verification of supervisory control systems.

Plants, specifications and supervisors as immutable automata
(:mod:`verifier.automaton`), their synchronous product explored on the fly
(:mod:`verifier.product`, :mod:`verifier.explore`), the classical checks
(:mod:`verifier.nonblocking`, :mod:`verifier.controllability`,
:mod:`verifier.language`), synthesis (:mod:`verifier.synthesis`,
:mod:`verifier.modular`), model files (:mod:`verifier.wmod`) and the CLI
(:mod:`verifier.cli`).
"""

__version__ = "0.1.0"
