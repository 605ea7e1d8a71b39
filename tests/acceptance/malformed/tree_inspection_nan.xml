<?xml version="1.0"?>
<root BTCPP_format="4" main_tree_to_execute="packaging" task="packaging">
  <BehaviorTree ID="packaging">
    <Parallel name="packaging" policy="success_on_one">
      <SimInspector name="inspector" script="2.5, nan:nan"/>
      <TCGSelector name="tcg">
        <SawyerAction name="PICK"/>
        <SawyerAction name="P_DQA"/>
        <SawyerAction name="P_SQA"/>
        <SawyerAction name="P_BOX"/>
      </TCGSelector>
    </Parallel>
  </BehaviorTree>
</root>
