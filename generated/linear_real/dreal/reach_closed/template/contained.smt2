; reachbc 0.1.0: spec `linear_real`, problem `reach_closed`, template with coefficients declared as constants
; condition `contained` (closed mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun a0 () Real)
(declare-fun a1 () Real)
(declare-fun a2 () Real)
(declare-fun a3 () Real)
(declare-fun a4 () Real)
(declare-fun a5 () Real)
(assert (<= 0.5 x))
(assert (<= x 1.0))
(assert (<= (- 0.25) y))
(assert (<= y 0.25))
(assert (not (and (<= (- 1.25) x) (<= x 1.25) (<= (- 1.25) y) (<= y 1.25))))
(check-sat)
(exit)
