; reachbc 0.1.0: spec `linear_real`, problem `reach_closed`, certificate `too_small`
; condition `boundary` (closed mode): B(x) > 0 for every x on the boundary of the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.5 + x^2 + y^2
; dialect: z3, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :produce-models true)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 1.25) x))
(assert (<= x 1.25))
(assert (<= (- 1.25) y))
(assert (<= y 1.25))
(assert (or (= x (- 1.25)) (= x 1.25) (= y (- 1.25)) (= y 1.25)))
(assert (<= (+ (- 0.5) (* x x) (* y y)) 0.0))
(check-sat)
(exit)
