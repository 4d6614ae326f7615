; reachbc 0.1.0: spec `linear_complex`, problem `reach`, certificate `shrunk`
; condition `boundary` (closed mode): B(x) > 0 for every x on the boundary of the working region Xb
; this file asserts the negation of the condition
; B(x) = -1 + 5*x*y + 3.5*x^2 + 15*y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= (- 1.0) x))
(assert (<= x 1.0))
(assert (<= (- 0.5) y))
(assert (<= y 0.5))
(assert (or (= x (- 1.0)) (= x 1.0) (= y (- 0.5)) (= y 0.5)))
(assert (<= (+ (- 1.0) (* 5.0 x y) (* 3.5 (* x x)) (* 15.0 (* y y))) 0.0))
(check-sat)
(exit)
