; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `shrunk`
; condition `contained` (closed mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; B(x) = -1 + 5*x*y + 3.5*x^2 + 15*y^2
; dialect: cvc5, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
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
