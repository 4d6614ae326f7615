; reachbc 0.1.0: spec `car`, problem `step`, certificate `too_tight`
; condition `unsafe` (working-region mode): B(x) > 0 for every x in the unsafe set Xu within the working region Xb
; this file asserts the negation of the condition
; B(x) = -0.05 - x + 5*y^2
; dialect: dreal, logic: QF_NRA
; unsat proves the condition; a model is a counterexample.
(set-option :precision 0.001)
(set-logic QF_NRA)
(declare-fun x () Real)
(declare-fun y () Real)
(declare-fun theta () Real)
(assert (<= (- 1.0) x))
(assert (<= x (- 0.25)))
(assert (<= (- 1.0) y))
(assert (<= y 1.0))
(assert (<= (- 0.3) x))
(assert (<= x 4.5))
(assert (<= (- 0.3) y))
(assert (<= y 0.3))
(assert (<= (- 0.1) theta))
(assert (<= theta 0.2))
(assert (<= (- 0.5) (+ x y)))
(assert (<= (+ x y) 4.7))
(assert (<= (- 0.5) (+ x (* (- 1.0) y))))
(assert (<= (+ x (* (- 1.0) y)) 4.7))
(assert (<= (+ (- 0.05) (* (- 1.0) x) (* 5.0 (* y y))) 0.0))
(check-sat)
(exit)
