; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `circle`
; condition `contained` (closed mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.5 + x^2 + y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= 0.4 x))
(assert (<= x 0.6))
(assert (<= (- 0.1) y))
(assert (<= y 0.1))
(assert (not (and (<= (- 1.0) x) (<= x 1.0) (<= (- 0.5) y) (<= y 0.5))))
(check-sat)
(exit)
