(define (stream svip)
  ; contacting pose g_o and object-centric trajectory tau_o from the generator conditioned on the object's cloud C_o
  (:stream sample-grasp
    :inputs (?h ?o)
    :domain (Graspable ?h ?o)
    :outputs (?g ?tau)
    :certified (and (Grasp ?h ?o ?g) (GraspTraj ?h ?o ?g ?tau)))
  ; inverse kinematics of tau_o placed at pose p: the approach configuration q and the joint-space approach t
  (:stream ik
    :inputs (?h ?o ?p ?g ?tau)
    :domain (and (Pose ?o ?p) (GraspTraj ?h ?o ?g ?tau))
    :outputs (?q ?t)
    :certified (and (Kin ?h ?o ?p ?g ?q ?t) (Conf ?h ?q) (GraspConf ?h ?o ?g ?q) (ReachConf ?h ?q)))
  ; a stable pose of o in region r
  (:stream sample-placement
    :inputs (?o ?r)
    :domain (Stackable ?o ?r)
    :outputs (?p)
    :certified (and (Pose ?o ?p) (Supported ?o ?p ?r)))
  ; start and end configurations q_pre, q_eff of skill a from the q generator
  (:stream sample-biop-conf
    :inputs (?a ?hl ?hr)
    :domain (BiArms ?a ?hl ?hr)
    :outputs (?ql ?qr ?ql2 ?qr2)
    :certified (and (BiConf ?a ?ql ?qr ?ql2 ?qr2) (BiStart ?a ?ql ?qr) (Conf ?hl ?ql) (Conf ?hr ?qr) (Conf ?hl ?ql2) (Conf ?hr ?qr2) (ReachConf ?hl ?ql) (ReachConf ?hr ?qr)))
  ; collision-free joint path (OMPL) of an empty gripper's arm to where it picks or starts a skill
  (:stream plan-free-motion
    :inputs (?h ?q1 ?q2)
    :domain (and (Conf ?h ?q1) (ReachConf ?h ?q2))
    :outputs (?t)
    :certified (FreeMotion ?h ?q1 ?t ?q2))
  ; collision-free joint path (OMPL) of an arm holding o at grasp g, from where it picked o
  (:stream plan-holding-motion
    :inputs (?h ?o ?g ?q1 ?q2)
    :domain (and (GraspConf ?h ?o ?g ?q1) (ReachConf ?h ?q2))
    :outputs (?t)
    :certified (HoldingMotion ?h ?o ?g ?q1 ?t ?q2))
  ; IsReachable(h, p)
  (:stream test-reachable
    :inputs (?h ?o ?p)
    :domain (and (Graspable ?h ?o) (Pose ?o ?p))
    :outputs ()
    :certified (Reachable ?h ?p))
  ; arm h at q stays clear of o resting at p
  (:stream test-cfree-conf
    :inputs (?h ?q ?o ?p)
    :domain (and (ReachConf ?h ?q) (Pose ?o ?p))
    :outputs ()
    :certified (CFreeConf ?h ?q ?o ?p))
  ; the validator xi: skill a started at (ql, qr) stays clear of o at p
  (:stream test-safe-biop
    :inputs (?a ?ql ?qr ?o ?p)
    :domain (and (BiStart ?a ?ql ?qr) (Pose ?o ?p))
    :outputs ()
    :certified (BiOpClear ?a ?ql ?qr ?o ?p))
  ; poses p, p2 of the joined pair resting on region r and both arms' straight carry t there from where skill a leaves them (q, q2), by IK
  (:stream plan-joined-placement
    :inputs (?a ?h ?h2 ?ql ?qr ?q ?q2 ?o ?o2 ?g ?g2 ?r)
    :domain (and (BiArms ?a ?h ?h2) (BiConf ?a ?ql ?qr ?q ?q2) (BiHolds ?a ?h ?o) (BiHolds ?a ?h2 ?o2) (Grasp ?h ?o ?g) (Grasp ?h2 ?o2 ?g2) (Stackable ?o ?r))
    :outputs (?p ?p2 ?t)
    :certified (JoinedPlacement ?h ?o ?g ?q ?h2 ?o2 ?g2 ?q2 ?r ?p ?p2 ?t))
  ; skill a can start with h holding o at grasp g: as its demonstrations held o
  (:stream test-biop-grasp
    :inputs (?a ?h ?o ?g)
    :domain (and (BiHolds ?a ?h ?o) (Grasp ?h ?o ?g))
    :outputs ()
    :certified (BiHoldGrasp ?a ?h ?o ?g))
  ; a level pose of leaning o on region r, shifted along its axis toward its low end off the support under its raised end, clear of the other objects
  (:stream sample-level-placement
    :inputs (?o ?r)
    :domain (and (Leaning ?o) (Stackable ?o ?r))
    :outputs (?p)
    :certified (and (Pose ?o ?p) (Supported ?o ?p ?r) (LevelPlacement ?o ?p)))
)
