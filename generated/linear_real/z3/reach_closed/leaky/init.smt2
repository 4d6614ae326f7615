; reachbc 0.1.0: spec `linear_real`, problem `reach_closed`, certificate `leaky`
; condition `init` (closed mode): B(x) <= 0 for every x in the initial set X0
; this file asserts the negation of the condition
; B(x) = -2 + x^2 + y^2
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= 0.5 x))
(assert (<= x 1.0))
(assert (<= (- 0.25) y))
(assert (<= y 0.25))
(assert (> (+ (- 2.0) (* x x) (* y y)) 0.0))
(check-sat)
(exit)
