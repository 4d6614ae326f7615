; reachbc 0.1.0: spec `linear_real`, problem `reach_hull`, certificate `too_small`
; condition `contained` (working-region mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.5 + x^2 + y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(assert (<= 0.5 x))
(assert (<= x 1.0))
(assert (<= (- 0.25) y))
(assert (<= y 0.25))
(assert (not (and (<= (- 0.1) x) (<= x 1.1) (<= (- 0.35) y) (<= y 0.35) (<= (- 0.35) (+ x y)) (<= (+ x y) 1.35) (<= (- 0.35) (+ x (* (- 1.0) y))) (<= (+ x (* (- 1.0) y)) 1.35))))
(check-sat)
(exit)
