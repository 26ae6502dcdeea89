"""The probe test: F_max of a garment from a slow sphere push, with no controller in it.

The paper (section III-B) defines F_max as "the maximum contact force that can be exerted
on the cloth without tearing it", measured from the simulator. This module measures it
with the cloth stepper alone (`systems.cloth.ClothStepper`), the same solver settings the
trials use, and one probe: a sphere (a zero-length capsule) of a haptic sensor's radius.

Protocol (fixed before any garment was measured; the same for every garment):

1. The garment hangs from its pins under gravity, with the trial's cloth parameters, for
   `settle_time` [s] (the trials' settling phase, 2 s) with the probe far away.
2. Sites, from the settled garment:
   - each route loop that has a free (unpinned) vertex: the free rim vertex lowest in z,
     pressed from the loop's centroid outward, along (vertex - centroid) (the load of a
     limb that catches an opening's rim and drags it, which tensions the cloth between
     the rim and the pins); a loop that is pinned all round holds no cloth to press;
   - `body_sites` (3) body points: the free vertices that lie neither on a loop nor within
     two probe radii of a pinned or loop vertex, sorted by settled height (then index),
     taken at quantiles 1/4, 1/2, 3/4; each pressed from inside the garment outward, along
     its settled vertex normal oriented away from the garment's centroid (a limb inside a
     garment presses its cloth outward).
3. At each site, from the settled state, the probe starts `APPROACH_GAP` (1 cm) short of
   contact (its surface that far from the vertex, counting the cloth thickness) and moves
   along the site's direction at `PROBE_SPEED` (0.05 m/s: 0.5 mm per 10 ms step, a tenth
   of the 5 mm cloth thickness, so the push is quasi-static) for up to `MAX_DEPTH` past
   contact. Each step records the displacement [m] (probe travel past the point at which
   its surface, counting the cloth thickness, reaches the site vertex's settled
   position), the binned force [N] (Eq. 2 before the division by F_max: the magnitude of
   the summed contact forces of the vertices nearest the probe, i.e. all of them, as a
   lone sensor would bin them) and the largest edge strain [-] anywhere in the garment.
4. The garment leaves its intact regime at the first step at which, whichever comes
   first:
   - `strain`: an edge's strain (length / rest length - 1) reaches the fabric's limit
     strain (the same rule as a trial's `torn`);
   - `punch_through`: the cloth surface passes inside the probe, i.e. some triangle comes
     within half the probe radius of its centre. The collision keeps every particle
     outside the sphere, so a probe that gets through the cloth does so between
     particles; with its centre that deep, more than half the sphere is through the
     surface, which a real fabric does not allow without tearing.
   The site's F_max is the largest binned force up to and including that step: every
   smaller force was borne by the intact garment.
5. If neither happens within `MAX_DEPTH` (0.2 m, about the length of an adult hand: a
   hand-sized push), the site reports limit `depth` and its F_max is the largest force
   the garment bore during the whole push. Real fabrics can take far more than a hand
   exerts before they break, and a hanging garment swings or slides away before it is
   stretched; then this lower bound of the tearing force decides, because it is the
   conservative side: no controller is allowed a force the cloth has not been seen to
   bear intact, and it is the largest force a hand-sized push can put on that garment.
6. The garment's F_max is the lower median over the sites (the site value at index
   (n - 1) // 2 of the sorted values: an actual site's value, so its deciding limit is
   well defined; for an even count it is the more conservative middle value); the spread
   is the lowest and highest site value. `limit` is that median site's limit.

An unstable cloth (the stepper reports it) is an error, never a result.
"""
