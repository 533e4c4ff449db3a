<?xml version="1.0" encoding="UTF-8"?>
<!-- Stage 1 with cars in view: the robots of skills.rou.xml, and a SUMO car ahead of each. Skills
     learned alone (skills.rou.xml, the paper's single-vehicle setting) have never seen a car close
     in their camera; in merge the merger drives up to the blocker, and the failed runs of the
     comparison leave the road there. These cars drive about as fast as the robots (0.10 and
     0.16 m/s against 0.04-0.14 outside a lane change), so they stay ahead: under the scripted
     skills the nearest car comes within 0.5-1.1 m (centres) in every episode, with no collision
     (tests/test_scenario_suite.py). -->
<routes>
    <vType id="robot" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.20" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="0,0.6,1">
        <param key="hero_sumo.role" value="learner"/>
    </vType>
    <vType id="pacer" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.10" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.3,0.1"/>
    <vType id="runner" length="0.20" width="0.15" minGap="0.05" maxSpeed="0.16" accel="0.1" decel="0.2"
           emergencyDecel="0.4" sigma="0" color="1,0.8,0.1"/>
    <route id="straight" edges="road"/>
    <vehicle id="skill_0" type="robot" route="straight" depart="0" departLane="0" departPos="1.0"/>
    <vehicle id="skill_1" type="robot" route="straight" depart="0" departLane="1" departPos="5.0"/>
    <vehicle id="pacer_0" type="pacer" route="straight" depart="0" departLane="0" departPos="2.0" departSpeed="0.08"/>
    <vehicle id="runner_1" type="runner" route="straight" depart="0" departLane="1" departPos="5.6" departSpeed="0.1"/>
</routes>
