(define (problem p1) (:domain blocks)
  (:objects a b c d - block)
  (:init (clear a) (clear b) (clear c) (clear d) (ontable a) (ontable b) (ontable c) (ontable d) (handempty))
  (:goal (and <HYPOTHESIS>)))
