<?xml version="1.0"?>
<!-- The collaborative packaging task (Sawyer) with a simulated inspector in parallel.
     `tcg-bt run packaging.xml`; the inspector is injected (random or scripted). -->
<root BTCPP_format="4" main_tree_to_execute="packaging" task="packaging">
  <BehaviorTree ID="packaging">
    <Parallel name="packaging" policy="success_on_one">
      <SimInspector name="inspector"/>
      <TCGSelector name="tcg">
        <SawyerAction name="PICK"/>
        <SawyerAction name="P_DQA"/>
        <SawyerAction name="P_SQA"/>
        <SawyerAction name="P_BOX"/>
      </TCGSelector>
    </Parallel>
  </BehaviorTree>
</root>
