; reachbc 0.1.0: spec `car`, problem `step`, certificate `too_tight`
; condition `contained` (working-region mode): the initial set X0 lies inside the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.05 - x + 5*y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun theta () Real)
(assert (<= (- 0.1) x))
(assert (<= x 0.1))
(assert (<= (- 0.1) y))
(assert (<= y 0.1))
(assert (<= (- 0.05) theta))
(assert (<= theta 0.05))
(assert (not (and (<= (- 0.3) x) (<= x 4.5) (<= (- 0.3) y) (<= y 0.3) (<= (- 0.1) theta) (<= theta 0.2) (<= (- 0.5) (+ x y)) (<= (+ x y) 4.7) (<= (- 0.5) (+ x (* (- 1.0) y))) (<= (+ x (* (- 1.0) y)) 4.7))))
(check-sat)
(exit)
