<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 for s_bend.sumocfg: robots alone on the S-bend, one per lane and far apart, so the skills
     learn to keep and change lanes through both curves. -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="0.8"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="4.5"/>
</routes>
