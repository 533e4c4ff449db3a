<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 (skills): robots alone on the two-lane road, one per lane and far apart, so lane
     changes to the left and to the right are both practised (paper Sec. V-C: skills are learned
     in single-vehicle environments). -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.0"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="5.0"/>
</routes>
