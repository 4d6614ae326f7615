; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `circle`
; condition `boundary` (closed mode): B(x) > 0 for every x on the boundary of the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.5 + x^2 + y^2
; dialect: cvc5, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 1.0) x))
(assert (<= x 1.0))
(assert (<= (- 0.5) y))
(assert (<= y 0.5))
(assert (or (= x (- 1.0)) (= x 1.0) (= y (- 0.5)) (= y 0.5)))
(assert (<= (+ (- 0.5) (* x x) (* y y)) 0.0))
(check-sat)
(exit)
