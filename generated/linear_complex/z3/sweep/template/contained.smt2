; reachbc 0.1.0: spec `linear_complex`, problem `sweep`, template with coefficients declared as constants
; condition `contained` (closed mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun a0 () Real)
(declare-fun a1 () Real)
(declare-fun a2 () Real)
(declare-fun a3 () Real)
(declare-fun a4 () Real)
(declare-fun a5 () Real)
(assert (<= 0.4 x))
(assert (<= x 0.6))
(assert (<= (- 0.1) y))
(assert (<= y 0.1))
(assert (not (and (<= (- 3.0) x) (<= x 3.0) (<= (- 3.0) y) (<= y 3.0))))
(check-sat)
(exit)
